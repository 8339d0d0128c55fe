//! The firmware image: the [`flexloop_firmware::Board`] loop on QEMU's
//! mps2 boards (mps2-an500: Cortex-M7, built with `-C
//! target-cpu=cortex-m7`; mps2-an386: Cortex-M4F), fed from UART0 (the
//! board's first serial port; QEMU puts it on a Unix socket), polled.
//!
//! The clock is SysTick on the processor clock (25 MHz on both boards).
//! In a real-time run QEMU runs without `-icount`, so its virtual clock,
//! and SysTick with it, follows the host's monotonic clock: the watchdog's
//! time is the host's time, give or take the emulator's own stalls.
//!
//! On the host this binary only says where it runs.

#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "flexloop-firmware runs on a board: build it with --target thumbv7em-none-eabihf and run it under qemu-system-arm (docs/embedding.md)"
    );
    std::process::exit(2);
}

#[cfg(target_os = "none")]
#[allow(unsafe_code)] // memory-mapped registers
mod bare_metal {
    use core::ptr::{read_volatile, write_volatile};
    use core::sync::atomic::{AtomicU32, Ordering};
    use cortex_m_rt::{entry, exception};
    use flexloop_firmware::{Board, Clock};
    use flexloop_link::{Decoder, Frame, MAX_WIRE, Payload, encode};

    // SysTick, as crates/target counts it: 24-bit down-counter, wraps
    // counted by its exception.
    const SYST_CSR: *mut u32 = 0xE000_E010 as *mut u32;
    const SYST_RVR: *mut u32 = 0xE000_E014 as *mut u32;
    const SYST_CVR: *mut u32 = 0xE000_E018 as *mut u32;
    const SCB_ICSR: *const u32 = 0xE000_ED04 as *const u32;
    const RELOAD: u32 = 0x00FF_FFFF;
    static WRAPS: AtomicU32 = AtomicU32::new(0);

    #[exception]
    fn SysTick() {
        WRAPS.fetch_add(1, Ordering::Relaxed);
    }

    struct SysTick;

    impl Clock for SysTick {
        /// The mps2 boards' 25 MHz processor clock.
        const TICKS_PER_US: u64 = 25;

        fn ticks(&self) -> u64 {
            loop {
                let w1 = WRAPS.load(Ordering::SeqCst);
                // SAFETY: SysTick's registers, always mapped on Cortex-M.
                let cvr = unsafe { read_volatile(SYST_CVR) };
                let pending = unsafe { read_volatile(SCB_ICSR) } & (1 << 26) != 0;
                let w2 = WRAPS.load(Ordering::SeqCst);
                if w1 == w2 {
                    let extra = u64::from(pending && cvr > RELOAD / 2);
                    return (u64::from(w1) + extra) * (u64::from(RELOAD) + 1)
                        + u64::from(RELOAD - cvr);
                }
            }
        }
    }

    /// UART0 of the mps2 boards: an ARM CMSDK APB UART (QEMU
    /// hw/char/cmsdk-apb-uart.c): a data register, a state register (bit
    /// 0: transmit buffer full, bit 1: a received byte waits), a control
    /// register (bit 0: transmit, bit 1: receive enabled), and the baud
    /// divider, which must be at least 16 for the UART to run.
    mod uart {
        use super::{read_volatile, write_volatile};
        const BASE: usize = 0x4000_4000;
        const DATA: *mut u32 = BASE as *mut u32;
        const STATE: *const u32 = (BASE + 0x04) as *const u32;
        const CTRL: *mut u32 = (BASE + 0x08) as *mut u32;
        const BAUDDIV: *mut u32 = (BASE + 0x10) as *mut u32;

        pub fn enable() {
            // SAFETY: the UART's registers, mapped on both boards.
            unsafe {
                write_volatile(BAUDDIV, 16);
                write_volatile(CTRL, 0b11);
            }
        }

        pub fn read() -> Option<u8> {
            // SAFETY: as above; reading DATA takes the waiting byte.
            unsafe { (read_volatile(STATE) & 0b10 != 0).then(|| read_volatile(DATA) as u8) }
        }

        pub fn write(bytes: &[u8]) {
            for &b in bytes {
                // SAFETY: as above.
                unsafe {
                    while read_volatile(STATE) & 0b01 != 0 {}
                    write_volatile(DATA, u32::from(b));
                }
            }
        }
    }

    /// The stack's high-water mark, as crates/target measures it:
    /// cortex-m-rt (`paint-stack`) fills the stack with a known word at
    /// reset, and the lowest word no longer that is the deepest the stack
    /// has been. The scan reads the whole unused stack (up to 4 MiB here):
    /// off the loop, on a Query only.
    mod stack {
        use core::ptr::read_volatile;

        unsafe extern "C" {
            /// The stack's lowest address (cortex-m-rt's link.x: after .bss).
            static _stack_end: u32;
            /// The stack's top (the end of RAM).
            static _stack_start: u32;
        }

        /// (bytes used at the deepest, bytes in all).
        pub fn high_water() -> (u32, u32) {
            let end = (&raw const _stack_end) as usize;
            let start = (&raw const _stack_start) as usize;
            let mut a = end;
            while a < start {
                // SAFETY: an aligned word of the stack region; below the
                // live frames it is paint or an old frame's word, read as
                // plain data.
                if unsafe { read_volatile(a as *const u32) } != cortex_m_rt::STACK_PAINT_VALUE {
                    break;
                }
                a += 4;
            }
            let size = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
            (size(start - a), size(start - end))
        }
    }

    fn send(f: Frame) {
        let mut wire = [0u8; MAX_WIRE];
        // A frame the board builds always fits MAX_WIRE.
        if let Ok(n) = encode(&f, &mut wire) {
            uart::write(&wire[..n]);
        }
    }

    #[entry]
    fn main() -> ! {
        // SAFETY: SysTick's registers: reload, clear, then enable on the
        // processor clock with its exception (counts wraps).
        unsafe {
            write_volatile(SYST_RVR, RELOAD);
            write_volatile(SYST_CVR, 0);
            write_volatile(SYST_CSR, 0b111);
        }
        uart::enable();
        semihosting::println!("flexloop-firmware: waiting for a start frame on UART0");
        let clock = SysTick;
        let mut rx = Decoder::new();
        let mut board = Board::new();
        // Between frames: the next byte other than 0 begins one.
        let mut between = true;
        loop {
            match uart::read() {
                Some(b) => {
                    if between && b != 0 {
                        board.began(clock.ticks());
                    }
                    between = b == 0;
                    if let Some(frame) = rx.push(b) {
                        if matches!(frame.payload, Payload::Query) {
                            let (used, size) = stack::high_water();
                            board.usage(used, size, &mut send);
                        } else {
                            board.take(frame, &clock, &mut send);
                        }
                    }
                }
                None => board.idle(&clock, &mut send),
            }
        }
    }
}
