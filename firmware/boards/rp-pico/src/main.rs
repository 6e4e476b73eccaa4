//! The safety bridge on a Raspberry Pi Pico (RP2040, Cortex-M0+ at 125 MHz): UART0 (GP0 TX,
//! GP1 RX) is the link to the host (through a USB-serial adapter, or a Raspberry Pi's UART),
//! UART1 (GP4 TX, GP5 RX) the Dynamixel bus through a half-duplex TTL buffer (e.g. a
//! 74LVC2G241) whose direction is GP6 (high: the Pico transmits), and the RP2040's 1 MHz timer
//! the clock. As on `boards/mps2-an386`, the board layer is only its ports and its clock: the
//! loop is `nod_bridge::board::Runner`. This board is built in CI, not run: QEMU has no RP2040.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use fugit::RateExtU32;
use nod_bridge::board::{Board, Runner};
use panic_halt as _;
use rp2040_hal::{
    self as hal, Clock, Sio, Timer, Watchdog,
    gpio::bank0::{Gpio0, Gpio1, Gpio4, Gpio5, Gpio6},
    gpio::{FunctionSioOutput, FunctionUart, Pin, PullDown},
    pac,
    uart::{
        DataBits, Enabled, ReadErrorType, StopBits, UartConfig, UartDevice, UartPeripheral,
        ValidUartPinout,
    },
};

/// The host link's UART, writing only what its FIFO takes now: the HAL's `write` waits until
/// the whole buffer is in, and the bridge never waits for the host.
struct Link<D: UartDevice, P: ValidUartPinout<D>>(UartPeripheral<Enabled, D, P>);

impl<D: UartDevice, P: ValidUartPinout<D>> embedded_io::ErrorType for Link<D, P> {
    type Error = ReadErrorType;
}

impl<D: UartDevice, P: ValidUartPinout<D>> embedded_io::Read for Link<D, P> {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, ReadErrorType> {
        embedded_io::Read::read(&mut self.0, buf)
    }
}

impl<D: UartDevice, P: ValidUartPinout<D>> embedded_io::ReadReady for Link<D, P> {
    fn read_ready(&mut self) -> Result<bool, ReadErrorType> {
        embedded_io::ReadReady::read_ready(&mut self.0)
    }
}

impl<D: UartDevice, P: ValidUartPinout<D>> embedded_io::WriteReady for Link<D, P> {
    fn write_ready(&mut self) -> Result<bool, ReadErrorType> {
        Ok(self.0.uart_is_writable())
    }
}

impl<D: UartDevice, P: ValidUartPinout<D>> embedded_io::Write for Link<D, P> {
    /// What the FIFO takes, at least one byte (waiting for room for it, as `embedded-io`
    /// asks; the bridge only writes when there is room).
    fn write(&mut self, buf: &[u8]) -> Result<usize, ReadErrorType> {
        loop {
            match self.0.write_raw(buf) {
                Ok(rest) if rest.len() < buf.len() || buf.is_empty() => {
                    return Ok(buf.len() - rest.len());
                }
                Ok(_) | Err(nb::Error::WouldBlock) => {}
                Err(nb::Error::Other(never)) => match never {},
            }
        }
    }

    fn flush(&mut self) -> Result<(), ReadErrorType> {
        embedded_io::Write::flush(&mut self.0)
    }
}

/// The second-stage bootloader for the Pico's W25Q080 flash, which the boot ROM runs first.
#[unsafe(link_section = ".boot2")]
#[used]
static BOOT2: [u8; 256] = rp2040_boot2::BOOT_LOADER_W25Q080;

/// UART0's pins (GP0 TX, GP1 RX), UART1's (GP4 TX, GP5 RX) and the bus direction (GP6).
type HostPins = (
    Pin<Gpio0, FunctionUart, PullDown>,
    Pin<Gpio1, FunctionUart, PullDown>,
);
type BusPins = (
    Pin<Gpio4, FunctionUart, PullDown>,
    Pin<Gpio5, FunctionUart, PullDown>,
);
type Servos = UartPeripheral<Enabled, pac::UART1, BusPins>;
type Direction = Pin<Gpio6, FunctionSioOutput, PullDown>;

/// The Pico's crystal.
const XOSC_HZ: u32 = 12_000_000;

/// Both UARTs run at the Dynamixel bus's default of robot.toml (1 Mbps).
const BAUD: u32 = 1_000_000;

#[entry]
fn main() -> ! {
    // At reset every peripheral is there to take exactly once; without them nothing can run.
    let Some(mut p) = pac::Peripherals::take() else {
        panic!()
    };
    let mut watchdog = Watchdog::new(p.WATCHDOG);
    let Ok(clocks) = hal::clocks::init_clocks_and_plls(
        XOSC_HZ,
        p.XOSC,
        p.CLOCKS,
        p.PLL_SYS,
        p.PLL_USB,
        &mut p.RESETS,
        &mut watchdog,
    ) else {
        panic!()
    };
    let sio = Sio::new(p.SIO);
    let pins = hal::gpio::Pins::new(p.IO_BANK0, p.PADS_BANK0, sio.gpio_bank0, &mut p.RESETS);
    let config = || UartConfig::new(BAUD.Hz(), DataBits::Eight, None, StopBits::One);
    let peripheral_hz = clocks.peripheral_clock.freq();
    let Ok(host) = UartPeripheral::new(
        p.UART0,
        (pins.gpio0.into_function(), pins.gpio1.into_function()),
        &mut p.RESETS,
    )
    .enable(config(), peripheral_hz) else {
        panic!()
    };
    let Ok(servos) = UartPeripheral::new(
        p.UART1,
        (pins.gpio4.into_function(), pins.gpio5.into_function()),
        &mut p.RESETS,
    )
    .enable(config(), peripheral_hz) else {
        panic!()
    };
    let direction = pins.gpio6.into_push_pull_output();
    let timer = Timer::new(p.TIMER, &mut p.RESETS, &clocks);
    // The bridge's whole state in one static (it shows as .bss in `size`), not on the stack.
    type Pico = Runner<Link<pac::UART0, HostPins>, Servos, Direction>;
    let Some(runner) = cortex_m::singleton!(: Pico = Runner::new(Board {
        host: Link(host),
        servos,
        direction,
    })) else {
        panic!()
    };
    loop {
        let now_ms = (timer.get_counter().ticks() / 1000) as u32;
        runner.poll(now_ms);
    }
}
